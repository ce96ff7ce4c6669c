"""REST: the FastAPI app, its thin routers (one per area), dependencies and problem+json
answers; the work is the core's."""
