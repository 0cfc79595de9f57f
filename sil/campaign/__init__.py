"""Campaigns: many plant variants, scenarios and words per controller, run resumably into a folder."""
