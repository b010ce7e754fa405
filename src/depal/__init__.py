"""depal."""
