"""Files and recordings: the JSON formats and their schemas, scenarios, traces and MCAP recordings."""
