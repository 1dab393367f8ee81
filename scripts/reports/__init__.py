"""What a run shows: figures, the replay's checks, the CLI's text of a run, matplotlib without pyplot's global state."""
