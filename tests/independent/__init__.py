"""Independent implementations the tests hold the package's models against."""
