"""``python -m lsqi_prep.table``: regenerate ``schemas/table-1.md`` from the schema."""

from .schema import write_docs

print(f"wrote {write_docs()}")
