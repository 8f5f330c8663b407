"""Shipped studies (TOML files), installed as package data; found by name through
:mod:`orchestrator.apps.shipped`."""
