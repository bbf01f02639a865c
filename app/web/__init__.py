"""What the web faces share at the HTTP level: who may talk to them (the origin policy)."""
