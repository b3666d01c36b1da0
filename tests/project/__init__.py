"""Tests of the project as a whole: package layout, documentation, the hostile-input campaign."""
