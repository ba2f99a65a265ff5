"""How the program runs: process life and Ctrl-C (:mod:`.process`), progress lines on
stderr (:mod:`.progress`) and the one parallel executor (:mod:`.executor`)."""
