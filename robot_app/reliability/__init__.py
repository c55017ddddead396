"""The reliability campaign's tools: byte-stream fuzzers for the protocol parsers and
file mutators, shared by the test suite's short form and ``bench/reliability.py``."""
