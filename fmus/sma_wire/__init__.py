"""The Ni-Ti (Flexinol 200 HT) wire plant: current in; strain, resistance, power out."""
