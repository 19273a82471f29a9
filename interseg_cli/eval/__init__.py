"""interseg_cli.eval"""
