"""The paper's user study: its protocol's sessions read back, Tables I and II, the catch map
(Fig. 7), and simulated studies (`juggle study`, `juggle report`)."""
