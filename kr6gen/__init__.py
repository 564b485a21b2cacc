"""kr6gen: a robot arm's model file turned into verified C kernels for firmware."""

# the release, as pyproject.toml states it (tests/test_cli.py keeps the two equal);
# every manifest.json records it
__version__ = "0.1.0"
