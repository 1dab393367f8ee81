"""What the framework costs: the bench, its plain loop and peers, detection times, reference hashes."""
