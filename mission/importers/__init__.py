"""Importers: other building formats to `seek.site/v1` (`mission.site.Site`)."""
