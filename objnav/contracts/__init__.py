"""Wire contracts: pydantic request/response models of every service, in one place."""
