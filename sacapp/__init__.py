"""sacapp: the Qt lab application over the sac engine (holds no science)."""
