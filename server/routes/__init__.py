"""HTTP routes, one `APIRouter` per resource; storage errors become HTTP errors only here."""
