"""Figures and files a person looks at: top view, quality curves, error distributions."""
