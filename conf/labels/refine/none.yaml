# No refinement: the projected labels as they are (the default).
kind: none
