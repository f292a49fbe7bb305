"""One controller per dock or tab: its pane, its jobs and the part of the model it drives."""
