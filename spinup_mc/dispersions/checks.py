"""The config checks the plan and its phases share: an error that names the field and the rule."""


def fail(field, rule):
    raise ValueError(f"{field}: {rule}")


def check_mapping(spec, field, keys):
    """``spec`` is a mapping whose keys are all in ``keys``."""
    if not isinstance(spec, dict):
        fail(field, f"must be a mapping with keys {keys}, got {spec!r}")
    unknown = sorted(set(spec) - set(keys))
    if unknown:
        fail(field, f"unknown keys {unknown}; allowed {keys}")
