"""File formats. The only part of the package that reads or writes files."""
