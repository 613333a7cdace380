"""What is computed from a finished run: Table III metrics, the certificate, figures and run files."""
