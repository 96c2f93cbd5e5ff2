"""The benchmarks of ``flnn-sym bench``, kept beside the package in the source checkout."""
