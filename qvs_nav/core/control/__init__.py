"""The qualitative visual-servoing law (section 2.3) and the two baselines it is compared with."""
