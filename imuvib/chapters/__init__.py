"""Chapter modules: the figures, tables and glued facts of each notebook of the book, one module per notebook."""
