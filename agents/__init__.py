"""Policies for pursuit_env: the paper's scripted planners and learned agents."""
