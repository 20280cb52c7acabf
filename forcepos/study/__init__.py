"""The study: the report's plant, pole sets and scenarios, its tables, each notebook's cases and the findings (above the library, which never imports it)."""

__all__ = ["paper", "tables", "beyond", "digital", "robustness", "procedure", "findings"]
