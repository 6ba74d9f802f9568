"""Markdown for the reports: what a table cell must escape."""


def cell(text) -> str:
    """A label as a Markdown table cell: a "|" would end the cell (GitHub reads "\\|" inside code too)."""
    return str(text).replace("|", "\\|")
