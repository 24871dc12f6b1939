"""What a run means: step metrics, Bode, gain design, inverse models, characterisation,
bench checks, the design aid and the plots."""
