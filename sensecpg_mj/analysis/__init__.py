"""Analysis of episodes: gait measures (`gait`) and the paper's figures (`figures`)."""
