"""Chapter modules: one per notebook of the book, holding its figures, tables and the facts its prose cites."""
