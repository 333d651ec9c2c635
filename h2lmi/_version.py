"""The package version (one place; read by the sweep fingerprint too)."""

__version__ = "0.1.0"
