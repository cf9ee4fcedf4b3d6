"""A dust cloud in physical units: grain materials and the Cloud with its preset scenes."""
