"""interseg_cli.sim"""
