"""The remote fixed-time feedback laws, answering event samples with commands."""
