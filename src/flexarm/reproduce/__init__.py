"""One module per published study; each registers itself with ``@register_study``."""
