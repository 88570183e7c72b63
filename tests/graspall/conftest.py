"""The model tests share the tiny generated dataset of tests/conftest.py (``tiny_dataset``)."""
