"""Files the lessons ship with: the PUMA 560 URDF and the motion-capture recordings.

The folder lives at the top of the repository and is reached as ``lessons.assets`` (a symbolic
link in ``lessons/``), so ``importlib.resources`` finds it in a checkout, an editable install and
an installed wheel alike.
"""
