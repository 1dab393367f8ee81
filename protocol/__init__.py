"""The contract between zswarm processes: keys, messages, codec, session config, scenario."""
