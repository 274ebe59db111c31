"""Planning: the contact search and plan files (imports geometry and the root)."""
