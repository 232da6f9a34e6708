"""Control: the planned references (trajectory), fuzzy inference and the controllers."""
