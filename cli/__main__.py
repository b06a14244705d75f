"""`python -m cli` is `shadeline`."""
if __name__ == "__main__":          # not when a spawned worker process imports it
    from cli.main import console

    console()
