"""Starting a swarm: the launcher, hosts' world and agents, the fork server, certificates, run directories."""
