"""Robot brains (CBR and reactive attackers, defender, goalie) and the robot process."""
