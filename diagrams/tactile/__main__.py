"""``python -m diagrams.tactile --out PATH [--small]``: generate the tactile material data set."""

from diagrams.tactile._dataset import main

main()
