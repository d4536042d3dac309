"""Stubs generated from proto/calor/v1/calor.proto."""
