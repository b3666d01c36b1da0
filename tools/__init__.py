"""Tools of the repository that are not part of the package: output comparison, the hostile-input campaign."""
