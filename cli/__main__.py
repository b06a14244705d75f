"""`python -m cli` is `shadeline`."""
from cli.main import console

console()
