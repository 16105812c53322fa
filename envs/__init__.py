"""Gymnasium MuJoCo environments of the GAE paper (§6.2): registered on import."""
