"""Alembic migrations of the SEEK store (`seek db upgrade`); one file per schema version."""
