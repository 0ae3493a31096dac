"""Persistence: site files, SQLModel tables, engine and CRUD."""
