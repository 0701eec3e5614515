"""Test package (lets test modules import shared fixtures such as tests.jack_server)."""
