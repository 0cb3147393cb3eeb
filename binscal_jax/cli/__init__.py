"""The `binscal` command (`main`): one module a subcommand, each parsing its flags, calling the
library and printing."""
