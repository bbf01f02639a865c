"""Benchmarks and the headless protocol client they share with the tests."""
