"""Subcommands of `binscal` (see `binscal_jax.cli`)."""
