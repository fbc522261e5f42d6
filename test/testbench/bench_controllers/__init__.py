"""Controllers of the user's, as the test bench takes them (``controller: {python: ...}``)."""
