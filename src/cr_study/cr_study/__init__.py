"""The paper's study: the batch engine, the results schema, the claims, the figures and the sensitivity sweep."""
